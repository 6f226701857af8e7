"""Scenarios, episode costs and the Gymnasium wrappers of the pidgym plants."""
