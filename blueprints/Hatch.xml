<?xml version='1.0'?>
<HH>
<!-- A front-wheel-drive road hatchback for driver training. This assembly uses only the
     seed's format (appendix 7.5.1); the extensions are in its car and wheel files. -->
<Blueprint type="assembly" name="Hatch">

    <Car name="Body" file="Cars/Blueprints/hatch.xml" model="hatch" />

    <Wheels>
        <Wheel
            name="Wheel_FL"
            file="Cars/Blueprints/HatchWheel.xml"
            mount="Left Front"
        />

        <Wheel
            name="Wheel_FR"
            file="Cars/Blueprints/HatchWheel.xml"
            mount="Right Front"
        />

        <Wheel
            name="Wheel_RL"
            file="Cars/Blueprints/HatchWheel.xml"
            mount="Left Rear"
        />

        <Wheel
            name="Wheel_RR"
            file="Cars/Blueprints/HatchWheel.xml"
            mount="Right Rear"
        />
    </Wheels>

</Blueprint>
</HH>
