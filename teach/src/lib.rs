//! Teaching by demonstration (thesis ch. 8): demonstration alignment and constraint learning. Pure math.
