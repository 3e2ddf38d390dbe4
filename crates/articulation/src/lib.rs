//! Kinematic models of articulated objects (thesis ch. 4): link models, MLESAC + BFGS fitting, BIC selection, structure, priors. Pure math.
