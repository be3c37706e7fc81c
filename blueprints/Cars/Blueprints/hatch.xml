<?xml version="1.0" ?>
<HH>
  <!-- A front-wheel-drive road hatchback for driver training. It uses every Hempster
       extension of the seed's car format (appendix 7.5.2); each is marked below. -->
  <Blueprint id="hatch">
    <MyFirstCar name="Training Hatchback">

      <!-- Extension: vCentreOfMass_VRF. -->
      <RigidBody
        mass="1150.0"
        inertia="1800.0 450.0 1950.0"
        vCentreOfMass_VRF="0.0 0.0 0.0" />

      <!-- Extensions: idlespeed, inertia and the <TorqueCurve> children
           (speed:torque pairs in rad/s and N·m). -->
      <Engine
        torque="190.0"
        maxspeed="680.0"
        idlespeed="85.0"
        inertia="0.15">
        <TorqueCurve throttle="full" points="0:95 85:120 200:175 330:190 480:180 600:160 680:140" />
        <TorqueCurve throttle="zero" points="0:0 85:-8 680:-35" />
      </Engine>

      <!-- Extensions: ratios, reverse, finaldrive, shifttime. -->
      <Gearbox
        autogears="1"
        ratios="3.45 1.95 1.35 1.03 0.81"
        reverse="3.2"
        finaldrive="3.9"
        shifttime="0.25" />

      <!-- Extension elements: <Clutch>, <Differential>, <Aerodynamics>, <Collider>. -->
      <Clutch torque="300.0" />

      <Differential type="open" />

      <Aerodynamics
        dragarea="0.68"
        liftarea="0.1"
        vCentre_VRF="0.0 0.0 0.1" />

      <Collider
        halfextents="0.85 2.0 0.6"
        vOffset_VRF="0.0 0.0 0.25" />

      <!-- Extensions on every <Prismatic>: MinLength, MaxLength, Toe. -->
      <Suspension>
        <Prismatic
          name="Left Front"
          vJointMount_VRF="-0.74 1.05 -0.05"
          vJointAxis_VRF="0.0 0.0 -1.0"
          vRollPoint_VRF="0.0 1.05 -0.45"
          vRollAxis_VRF="0.0 1.0 0.0"
          DefaultRotation="3.14159265"
          MaxSteeringRotation="0.6"
          Drive="1.0"
          Brake="1.0"
          HandBrake="0.0"
          BrakeTorque="1600.0"
          Inertia="0.9"
          Mass="22.0"
          SpringLength="0.28"
          SpringStiffness="32000.0"
          DampingBump="2200.0"
          DampingRebound="3200.0"
          MinLength="0.08"
          MaxLength="0.28"
          Toe="0.0" />

        <Prismatic
          name="Right Front"
          vJointMount_VRF="0.74 1.05 -0.05"
          vJointAxis_VRF="0.0 0.0 -1.0"
          vRollPoint_VRF="0.0 1.05 -0.45"
          vRollAxis_VRF="0.0 1.0 0.0"
          DefaultRotation="0.0"
          MaxSteeringRotation="0.6"
          Drive="1.0"
          Brake="1.0"
          HandBrake="0.0"
          BrakeTorque="1600.0"
          Inertia="0.9"
          Mass="22.0"
          SpringLength="0.28"
          SpringStiffness="32000.0"
          DampingBump="2200.0"
          DampingRebound="3200.0"
          MinLength="0.08"
          MaxLength="0.28"
          Toe="0.0" />

        <Prismatic
          name="Left Rear"
          vJointMount_VRF="-0.73 -1.55 -0.05"
          vJointAxis_VRF="0.0 0.0 -1.0"
          vRollPoint_VRF="0.0 -1.55 -0.35"
          vRollAxis_VRF="0.0 1.0 0.0"
          DefaultRotation="3.14159265"
          MaxSteeringRotation="0.0"
          Drive="0.0"
          Brake="0.6"
          HandBrake="1.0"
          BrakeTorque="1000.0"
          Inertia="0.9"
          Mass="20.0"
          SpringLength="0.28"
          SpringStiffness="27000.0"
          DampingBump="2200.0"
          DampingRebound="3200.0"
          MinLength="0.08"
          MaxLength="0.28"
          Toe="0.0" />

        <Prismatic
          name="Right Rear"
          vJointMount_VRF="0.73 -1.55 -0.05"
          vJointAxis_VRF="0.0 0.0 -1.0"
          vRollPoint_VRF="0.0 -1.55 -0.35"
          vRollAxis_VRF="0.0 1.0 0.0"
          DefaultRotation="0.0"
          MaxSteeringRotation="0.0"
          Drive="0.0"
          Brake="0.6"
          HandBrake="1.0"
          BrakeTorque="1000.0"
          Inertia="0.9"
          Mass="20.0"
          SpringLength="0.28"
          SpringStiffness="27000.0"
          DampingBump="2200.0"
          DampingRebound="3200.0"
          MinLength="0.08"
          MaxLength="0.28"
          Toe="0.0" />
      </Suspension>
    </MyFirstCar>
  </Blueprint>
</HH>
