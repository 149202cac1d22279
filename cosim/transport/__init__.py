"""Message transports: the lockstep protocol in one process or over Zenoh, behind one tick loop."""
