"""spindle-twin: MuJoCo digital twin of an aerostatic-bearing UPM spindle."""
