"""The session's files: the session folder (manifest, trial CSVs, journal), where its bytes go,
the software it came from, its lock, its clock record, and how a previous run ended as found on
resume. What a run writes, apart from the run that writes it."""
