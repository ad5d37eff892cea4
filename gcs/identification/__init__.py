"""Vehicle modelling (issue #8): bench fits, identification manoeuvres, the twin and its report."""
