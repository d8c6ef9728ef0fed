"""Stage package scene."""
