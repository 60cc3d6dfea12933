"""iac_campaign: Monte Carlo campaigns over scenarios (ROS-free; scripts/campaign.py is the command)."""
