"""Stage package dataset."""
