"""The live view (`tac view`): the running graph served to Foxglove over its WebSocket protocol.

``schemas`` (ros2msg definitions from the installed .msg files), ``derived`` (the decision summary
and each DC's on/off, ROS-free), ``bridge`` (raw rclpy subscriptions -> Foxglove channels),
``layout`` (the shipped Foxglove layouts, config/foxglove/), ``cli`` (`tac view`).
"""
