"""The driving-simulator window: people drive the study's streets and their runs are recorded."""
