<!-- The paper robot (section 4 of the paper; plant/robot.py WmrParams) as a MuJoCo model.
     Every mass, inertia and friction value and where it comes from: docs/mujoco.md, "The shipped robot".
     Frames: x forward (the heading), y to the left, z up; the base body's origin is M, the
     midpoint of the wheel axes, at the axle height r = 0.15 m. -->
<mujoco model="paper_robot">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <default>
    <!-- soft-onset contacts: a wheel spinning well above its traction stays on the floor
         (the default solimp 0.9 0.95 0.001 made a sliding wheel hop; docs/mujoco.md) -->
    <geom solref="0.01 1" solimp="0.9 0.99 0.002"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
    <default class="tyre">
      <!-- a sphere of the wheel's radius: one contact point under the axle, as the paper's
           rolling constraint has it (a cylinder's contacts sit on its two rims and scrub
           yaw). It touches the floor only through the explicit <pair> of scene.xml, whose
           slow friction reference keeps a sliding tyre on the floor (docs/mujoco.md) -->
      <geom type="sphere" size="0.15" condim="3" friction="0.9 0.005 0.0001"
            contype="0" conaffinity="0" group="3" rgba="0 0 0 0"/>
    </default>
    <default class="caster">
      <!-- frictionless: condim 1 and priority 2, so the floor's friction is not used -->
      <geom type="sphere" size="0.03" condim="1" friction="0 0 0" priority="2"
            contype="1" conaffinity="0" group="3" rgba="0.3 0.3 0.3 1"/>
    </default>
    <default class="wheel_joint">
      <!-- I_w = 0.1 kg.m2 about the axle: 0.0225 in the wheel body (a 2 kg disc of radius
           0.15 m, m r^2 / 2) and the rest, 0.0775, what the gearbox reflects of the rotor -->
      <joint type="hinge" axis="0 1 0" armature="0.0775" damping="0"/>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.15">
      <freejoint name="base_free"/>
      <!-- m_G = 10 kg, G a = 0.2 m ahead of M, 0.08 m below the axle (low battery: keeps the
           casters loaded under acceleration); I_G = 4 kg.m2 about the vertical through G.
           Roll and pitch inertias are not in the paper: a flat plate's, Ixx + Iyy >= Izz. -->
      <inertial pos="0.2 0 -0.08" mass="10" diaginertia="1.8 2.4 4.0"/>
      <geom name="deck" class="visual" type="box" pos="0.15 0 0.02" size="0.4 0.22 0.02" rgba="0.2 0.4 0.7 1"/>
      <!-- the caster that carries the front: 0.45 m ahead of M, touching the floor -->
      <geom name="caster_front" class="caster" pos="0.45 0 -0.12"/>
      <!-- a wheelie bar: 0.3 m behind M, 0.01 m above the floor; touches only when the
           chassis pitches up by more than 0.033 rad -->
      <geom name="caster_rear" class="caster" pos="-0.3 0 -0.11"/>
      <body name="wheel_R_body" pos="0 -0.3 0">
        <joint name="wheel_R" class="wheel_joint"/>
        <!-- m_w = 2 kg; about the axle (y) 0.0225 (plus the armature: I_w = 0.1);
             about the diameter (x, z) I_D = 0.05 kg.m2 -->
        <inertial pos="0 0 0" mass="2" diaginertia="0.05 0.0225 0.05"/>
        <geom name="tyre_R" class="tyre"/>
        <geom name="wheel_R_visual" class="visual" type="cylinder" size="0.15 0.02" euler="1.5707963267948966 0 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="wheel_L_body" pos="0 0.3 0">
        <joint name="wheel_L" class="wheel_joint"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.05 0.0225 0.05"/>
        <geom name="tyre_L" class="tyre"/>
        <geom name="wheel_L_visual" class="visual" type="cylinder" size="0.15 0.02" euler="1.5707963267948966 0 0" rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- ideal torque motors with the lab's limit, 20 N.m (docs/lab-conditions.md); the plant's
         tau_limit applies before this -->
    <motor name="motor_R" joint="wheel_R" gear="1" ctrlrange="-20 20"/>
    <motor name="motor_L" joint="wheel_L" gear="1" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
