"""What a run leaves: its records (`records`), its figures of merit (`metrics`) and the report (`report`)."""
