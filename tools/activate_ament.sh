
# activate_ament (appended by the Makefile): the Jazzy wheels make the venv an ament prefix, so
# that ament_index_python (and ros2run where it exists) find fjedr_ros and fjedr_msgs in it.
case ":${AMENT_PREFIX_PATH:-}:" in
    *":$VIRTUAL_ENV:"*) ;;
    *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
