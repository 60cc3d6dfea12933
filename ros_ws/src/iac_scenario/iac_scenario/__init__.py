"""Scenario/config layer: YAML scenario files -> the typed, frozen configuration of iac_core.config."""
