mocap_module(mocap_synth data-synth DEPS mocap_formats mocap_core)
