<?xml version='1.0'?>
<HH>
<Blueprint id="RearTyre">
  <Wheel
    name                    ="Rear Wheel"
    Width                   ="0.35"
    HubOffset   ="0.0"
    Radius                  ="0.33"
  />
  <Tyre
    name                    ="A Rear Tyre"
    Radius                  ="0.33"
    LateralStiffness       ="2.6e5"
    VerticalStiffness      ="2.0e5"
    TorsionalStiffness     ="3.0e4"
    MyLat                   ="1.4"
    MyLong                  ="1.5"
    MySlide                 ="1.2"
    SlipPeakLat            ="0.2"
    SlipSlideLat           ="0.5"
    StiffnessLat           ="6.0e4"
    SlipPeakLong           ="0.15"
    SlipSlideLong          ="0.5"
    StiffnessLong          ="9.0e4"
  />
</Blueprint>
</HH>
