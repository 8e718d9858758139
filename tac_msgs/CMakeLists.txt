cmake_minimum_required(VERSION 3.16)
project(tac_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PmuSample.msg"
  "msg/PmuBatch.msg"
  "msg/PmuFrame.msg"
  "msg/FaultEvent.msg"
  "msg/SwitchCommand.msg"
  "msg/DcStatus.msg"
  "msg/CoordinationDecision.msg"
  "msg/LockstepTick.msg"
  "msg/LockstepAck.msg"
  "msg/PlantEnergy.msg"
  "srv/InjectFault.srv"
  "srv/SetInService.srv"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
