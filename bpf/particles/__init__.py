"""The particles: ellipse shapes and arclength collocation, their kinematics (Adams–Bashforth),
contacts and repulsion, random placement, and the wall-corrected ring with its error estimate."""
