"""What every board shares: the core interface the node sees, the target queue (limits, e-stop),
counters, reconnection, the line's byte time, the shared /diagnostics parts and the params
interface. Imports no board."""
