"""The swarm's security: keys, TLS + access control for Zenoh, signed messages.

One concept a module:

    keydir        the key directory: swarm CA, one Ed25519 key + X.509 certificate per node
    keyring       trusted signers checked against the CA; the CA-signed revocation list
    envelope      seal / open: the signed envelope around every payload
    replay        the replay window (per signer and boot; stamp window)
    zenoh_config  each node's Zenoh config: TLS only, mutual auth, ACL by common name
    node          one node's keys loaded at start, who signs which key, the receive guard
    command       `visswarm-fly keys init|add|revoke|zenoh-config`
"""
