"""Message transports: the lockstep step protocol over an in-process bus or over Zenoh."""
