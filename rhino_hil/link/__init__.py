"""The host's end of the wire: transports chosen by URL, the protocol session, and the
owner of a spawned virtual device process."""
