"""Real lab trials (C3D, TRC, OpenSim files) read into one documented gait-trial format (:class:`GaitTrial`)."""
