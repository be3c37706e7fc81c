<?xml version='1.0'?>
<HH>
<Blueprint id="FrontTyre">
  <Wheel
    name                    ="Front Wheel"
    Width                   ="0.2"
    HubOffset   ="0.0"
    Radius                  ="0.3"
  />
  <Tyre
    name                    ="A Front Tyre"
    Radius                  ="0.3"
    LateralStiffness       ="2.3e5"
    VerticalStiffness      ="2.0e5"
    TorsionalStiffness     ="3.0e4"
    MyLat                   ="1.4"
    MyLong                  ="1.5"
    MySlide                 ="1.2"
    SlipPeakLat            ="0.2"
    SlipSlideLat           ="0.5"
    StiffnessLat           ="3.5e4"
    SlipPeakLong           ="0.15"
    SlipSlideLong          ="0.5"
    StiffnessLong          ="8.0e4"
  />
</Blueprint>
</HH>
