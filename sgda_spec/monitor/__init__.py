"""Monitor back ends of one compiled form: ``program`` lowers core formulas, ``offline`` runs them over
whole traces with numpy."""
