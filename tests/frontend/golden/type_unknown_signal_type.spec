signal speed: flaot
