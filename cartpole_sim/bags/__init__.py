"""rosbag2-compatible MCAP bags: message definitions, writer, reader and the recorder node."""
