"""The run's artifacts, one module each, with its path, reader and writer: feature tables
(features, feature_table), the selection and fits (selection), the detected segments
(segments), the evaluation (evaluation, correlation) and refine's curves (curves). Stages,
`sas_pipe.Run`, `sas-pipe info` and the benchmarks read and write a run through them."""
