"""The log contract: the MCAP schemas, the protobuf encoding, the session writer and reader, the metadata, `inspect`."""
