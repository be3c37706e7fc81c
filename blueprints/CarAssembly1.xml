<?xml version='1.0'?>
<HH>
<Blueprint type="assembly" name="CarAssembly1">

    <Car name="Body" file="Cars/Blueprints/p917.xml" model="p917" />

    <Wheels>
        <Wheel
            name="Wheel_FL"
            file="Cars/Blueprints/WheelFront.xml"
            mount ="Left Front"
        />

        <Wheel
            name="Wheel_FR"
            file="Cars/Blueprints/WheelFront.xml"
            mount ="Right Front"
        />

        <Wheel
            name="Wheel_RL"
            file="Cars/Blueprints/WheelRear.xml"
            mount ="Left Rear"
        />

        <Wheel
            name="Wheel_RR"
            file="Cars/Blueprints/WheelRear.xml"
            mount ="Right Rear"
        />
    </Wheels>

</Blueprint>
</HH>
