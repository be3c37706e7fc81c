<?xml version="1.0" ?>
<HH>
  <Blueprint id="p917">
    <MyFirstCar name="Porsche 917">

      <RigidBody
        mass="1000.0"
        inertia="900.0 300.0 1000.0" />

      <Engine
        torque="700.0"
        maxspeed="700.0" />

      <Gearbox autogears="1" />

      <Suspension>
        <Prismatic
          name="Left Front"
          vJointMount_VRF="-0.78 1.22 0.25"
          vJointAxis_VRF="0.0 0.0 -1.0"
          vRollPoint_VRF="0.0 1.42 0.3"
          vRollAxis_VRF="0.0 1.0 0.0"

          DefaultRotation="3.14659265"

          MaxSteeringRotation="0.2"
          Drive="0.0"
          Brake="1.0"
          HandBrake="0.0"
          BrakeTorque="1500.0"
          Inertia="1.0"
          Mass="30.0"
          SpringLength="0.3"

          SpringStiffness="50000.0"
          DampingBump="3000.0"

          DampingRebound="5000.0" />

        <!-- The seed's appendix 7.5.2 elides the next three as <Prismatic ... />;
             they are completed here in the same format. -->
        <Prismatic
          name="Right Front"
          vJointMount_VRF="0.78 1.22 0.25"
          vJointAxis_VRF="0.0 0.0 -1.0"
          vRollPoint_VRF="0.0 1.42 0.3"
          vRollAxis_VRF="0.0 1.0 0.0"

          DefaultRotation="0.0"

          MaxSteeringRotation="0.2"
          Drive="0.0"
          Brake="1.0"
          HandBrake="0.0"
          BrakeTorque="1500.0"
          Inertia="1.0"
          Mass="30.0"
          SpringLength="0.3"

          SpringStiffness="50000.0"
          DampingBump="3000.0"

          DampingRebound="5000.0" />

        <Prismatic
          name="Left Rear"
          vJointMount_VRF="-0.80 -1.08 0.25"
          vJointAxis_VRF="0.0 0.0 -1.0"
          vRollPoint_VRF="0.0 -1.08 0.25"
          vRollAxis_VRF="0.0 1.0 0.0"

          DefaultRotation="3.14159265"

          MaxSteeringRotation="0.0"
          Drive="1.0"
          Brake="0.8"
          HandBrake="1.0"
          BrakeTorque="1500.0"
          Inertia="1.2"
          Mass="35.0"
          SpringLength="0.3"

          SpringStiffness="60000.0"
          DampingBump="3500.0"

          DampingRebound="5500.0" />

        <Prismatic
          name="Right Rear"
          vJointMount_VRF="0.80 -1.08 0.25"
          vJointAxis_VRF="0.0 0.0 -1.0"
          vRollPoint_VRF="0.0 -1.08 0.25"
          vRollAxis_VRF="0.0 1.0 0.0"

          DefaultRotation="0.0"

          MaxSteeringRotation="0.0"
          Drive="1.0"
          Brake="0.8"
          HandBrake="1.0"
          BrakeTorque="1500.0"
          Inertia="1.2"
          Mass="35.0"
          SpringLength="0.3"

          SpringStiffness="60000.0"
          DampingBump="3500.0"

          DampingRebound="5500.0" />

      </Suspension>
    </MyFirstCar>
  </Blueprint>
</HH>
