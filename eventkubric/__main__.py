from eventkubric.cli import entry

entry()
