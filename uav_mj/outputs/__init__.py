"""What an episode leaves: its record, metrics, summary JSON and Rerun recording."""
