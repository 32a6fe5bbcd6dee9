"""What decides the motor torques: the control period (period), the LQR design (lqr), the engine's
linearisation (linearize), the Kalman filter of the realisable sensors (estimator), the platform
controller that runs them (feedback), and what it emits each period (record)."""
