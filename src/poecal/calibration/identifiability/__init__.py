"""What the data can determine: the identifiability analysis (rank, null directions,
observability indices, predicted accuracy) and the frames a fit keeps fixed, and why."""
