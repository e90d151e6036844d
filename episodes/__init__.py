"""Episode logs and what reads them: the log writer and reader, replay, plots, video, viewer."""
