"""The calibration verbs (`calibrate`, `validate`, `refit_base`, `cross_validate`), the stages of
`calibrate` (prepare, solve, assess), and what a fit returns: its results, the changes it made to
the model and its warnings in words."""
