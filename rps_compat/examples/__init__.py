"""Example scripts written like Robotarium user scripts (run each with ``python -m``).

v1: ``v1_go_to_poses``, ``v1_consensus_ring``. v2: ``v2_patrol``,
``v2_distance_sensor_stop``. Each imports ``rps_compat`` exactly as a user script
imports ``rps``, so changing the package name is all a submission needs.
"""
