"""fjedr_smc: a sliding-mode voltage controller, registered with fjedr_ros as controller `smc`."""
