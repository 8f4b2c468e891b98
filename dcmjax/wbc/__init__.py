"""Whole-body control over ``mjx.Data`` for any :class:`dcmjax.robots.Robot`: small pure
tasks, each giving a force or torque, combined by the rollouts in :mod:`dcmjax.sim`.

* :mod:`.kinematics`: CoM and its velocity, the soles (contact point, frame, corners),
  falls, the push wrench;
* :mod:`.ground_force`: the LIP ground force through the CoP, its split between the feet,
  and the stance legs' torques that make the ground carry it;
* :mod:`.torso`: the root's orientation moment, and its clip to the sole;
* :mod:`.swing`: the swing-foot path and the torques that track it;
* :mod:`.posture`: joint PD to the keyframe (legs weakly, everything else firmly);
* :mod:`.estimate`: the measured DCM (velocity mix, an estimator's lag and its compensation).
"""
