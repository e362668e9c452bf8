"""Result objects, plots, recordings, summaries and run reports."""
