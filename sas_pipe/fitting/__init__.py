"""The fits over demonstrations: the model (sas_pipe.model) applied to the feature tables
(sas_pipe.artifacts.features) as a map-reduce (mapreduce.py), one demonstration's statistics
(demo.py) and the per-step error trends (trends.py). select runs it over every space of the
library; refine over its `full` space."""
