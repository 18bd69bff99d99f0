"""Monitor back ends of one compiled form: ``program`` lowers core formulas into a ``Program``,
which ``offline`` runs over whole traces with numpy and the other back ends run their own way."""
