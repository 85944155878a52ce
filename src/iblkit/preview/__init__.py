"""Pictures people can look at: contact sheets of baked products, and preview renders."""
