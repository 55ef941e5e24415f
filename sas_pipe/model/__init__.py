"""The model of one fit: basis functions, the statistics of the paper's Fig. 2 and their solves,
the criteria that rank spaces, the bootstrap over folds, and the fit's settings (SelectConfig).
Pure numerics: no files, no stages."""
