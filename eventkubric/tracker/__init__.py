"""Stage package tracker."""
