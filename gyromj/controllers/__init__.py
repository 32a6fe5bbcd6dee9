"""What decides the motor torques: linearisation, LQR correction, inverse-dynamics feedforward.

Shipped as ``gyromj.controllers``. The control issue fills it; until then runs apply no motor torque
beyond the rotors' spin-speed servos.
"""
