"""Robot descriptions of bipedknee (xacro sources and generated URDFs), shipped as package data."""
