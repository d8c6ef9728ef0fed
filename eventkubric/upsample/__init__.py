"""Stage package upsample."""
