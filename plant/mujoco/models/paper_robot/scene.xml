<!-- The paper robot on a flat floor: what MujocoPlant loads by default. -->
<mujoco model="paper_robot_scene">
  <include file="robot.xml"/>

  <!-- 0.5 ms steps (the plant sets the step from physics_step and the communication step),
       elliptic friction cones, Newton's solver -->
  <option timestep="0.0005" integrator="implicitfast" cone="elliptic" solver="Newton"
          iterations="50" tolerance="1e-10" gravity="0 0 -9.81"/>

  <worldbody>
    <!-- friction below the tyres': the tyres' priority decides the contact's friction anyway -->
    <geom name="floor" type="plane" size="0 0 0.05" friction="0.9 0.005 0.0001" contype="1" conaffinity="1"
          rgba="0.8 0.8 0.8 1"/>
  </worldbody>
</mujoco>
