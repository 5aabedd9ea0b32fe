"""The swarm's security: keys, TLS + access control for Zenoh, signed messages.

One concept a module (this package uses `fadar`, which never imports it):

    keydir        the key directory: swarm CA, one Ed25519 key + X.509 certificate per node
    keyring       trusted signers checked against the CA; the CA-signed revocation list
    envelope      seal / open: the signed envelope around every payload
    replay        the replay window (per signer and boot; stamp window)
    zenoh_config  each node's Zenoh config: TLS only, mutual auth, ACL by common name
    node          one node's keys loaded at start, who signs which key, the receive guard
    signed_codec  the secure `fadar.codec.Codec`: seal on publish, open on receipt
    revocations   the revocation list in flight: the ground hands it out, every node takes it
    command       `visswarm-fly keys init|add|revoke|zenoh-config`
"""
