<!-- The paper robot on a flat floor: what MujocoPlant loads by default. -->
<mujoco model="paper_robot_scene">
  <include file="robot.xml"/>

  <!-- 0.5 ms steps (the plant sets the step from physics_step and the communication step),
       elliptic friction cones, Newton's solver -->
  <option timestep="0.0005" integrator="implicitfast" cone="elliptic" solver="Newton"
          iterations="50" tolerance="1e-10" gravity="0 0 -9.81"/>

  <worldbody>
    <!-- the casters touch it frictionless (their condim 1 and priority); the tyres only through
         the pairs below -->
    <geom name="floor" type="plane" size="0 0 0.05" friction="0.9 0.005 0.0001" contype="1" conaffinity="1"
          rgba="0.8 0.8 0.8 1"/>
  </worldbody>

  <contact>
    <!-- tyre on floor: mu 0.9 (the plant's mu_R / mu_L replace it), the contact's solref and
         solimp of robot.xml, and solreffriction 1 s: MuJoCo's convex contact trades the normal
         residual against the tangential one, so a tyre sliding at metres per second pushed itself
         off the floor (35 mm hops at 350 rad/s with the default); a slow friction reference
         asks for less tangential correction and keeps it down (0.1 mm, docs/mujoco.md) -->
    <pair geom1="tyre_R" geom2="floor" condim="3" friction="0.9 0.9 0.005 0.0001 0.0001"
          solref="0.01 1" solimp="0.9 0.99 0.002" solreffriction="1 1"/>
    <pair geom1="tyre_L" geom2="floor" condim="3" friction="0.9 0.9 0.005 0.0001 0.0001"
          solref="0.01 1" solimp="0.9 0.99 0.002" solreffriction="1 1"/>
  </contact>
</mujoco>
