<?xml version='1.0'?>
<HH>
<!-- The training hatchback's wheel, used on all four corners. Seed format (appendix 7.5.3)
     plus one extension: RollingResistance on the <Tyre>. -->
<Blueprint id="HatchTyre">
  <Wheel
    name                    ="Hatch Wheel"
    Width                   ="0.195"
    HubOffset               ="0.0"
    Radius                  ="0.31"
  />
  <Tyre
    name                    ="A Hatch Tyre"
    Radius                  ="0.31"
    LateralStiffness        ="1.8e5"
    VerticalStiffness       ="2.2e5"
    TorsionalStiffness      ="2.5e4"
    MyLat                   ="1.0"
    MyLong                  ="1.05"
    MySlide                 ="0.85"
    SlipPeakLat             ="0.14"
    SlipSlideLat            ="0.45"
    StiffnessLat            ="5.0e4"
    SlipPeakLong            ="0.12"
    SlipSlideLong           ="0.5"
    StiffnessLong           ="6.0e4"
    RollingResistance       ="0.011"
  />
</Blueprint>
</HH>
