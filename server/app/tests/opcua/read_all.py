"""A real OPC UA client for the OPC UA test (server/app/tests/opcua/main.rs).

usage: read_all.py opc.tcp://HOST:PORT/ [--secure CLIENT_CERT CLIENT_KEY USER PASSWORD_FILE]

Connects anonymously (security None), or with --secure over Basic256Sha256 SignAndEncrypt with
that client certificate (its application URI urn:featherlift:test-client) and that user; finds the namespace urn:featherlift:cell, browses
Objects/Featherlift, reads every variable (value, status, data type, rank, dimensions, access
levels, minimum sampling interval, description, node id), then tries to write each one back with its own value, and prints one JSON
object on stdout: {"namespace_index", "variables": {name: {...}}, "writes": {name: status},
"endpoints": [{"security_policy", "security_mode", "user_tokens"}]}.
NaN is printed as null (JSON has no NaN).
"""

import argparse
import asyncio
import json
import math

from asyncua import Client, ua
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256

NAMESPACE = "urn:featherlift:cell"


def plain(value):
    """The value as JSON: lists stay lists, NaN becomes None."""
    if isinstance(value, list):
        return [plain(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def status_name(code):
    return ua.StatusCode(code).name


async def array_dimensions(node):
    """The ArrayDimensions attribute; None where the node has none (a scalar)."""
    try:
        return await node.read_array_dimensions()
    except ua.UaStatusCodeError:
        return None


async def describe(node):
    data_value = await node.read_data_value(raise_on_bad_status=False)
    data_type = await node.read_data_type_as_variant_type()
    access = await node.read_attribute(ua.AttributeIds.AccessLevel)
    user_access = await node.read_attribute(ua.AttributeIds.UserAccessLevel)
    interval = await node.read_attribute(ua.AttributeIds.MinimumSamplingInterval)
    return {
        "node_id": node.nodeid.to_string(),
        "minimum_sampling_interval_ms": interval.Value.Value,
        "value": plain(data_value.Value.Value if data_value.Value else None),
        "status": data_value.StatusCode.name,
        "data_type": data_type.name,
        "value_rank": await node.read_value_rank(),
        "array_dimensions": await array_dimensions(node),
        "access_level": access.Value.Value,
        "user_access_level": user_access.Value.Value,
        "description": (await node.read_description()).Text,
    }, data_value


async def try_write(node, data_value):
    """Writes the variable's own value back; returns the server's status name."""
    try:
        await node.write_value(ua.DataValue(data_value.Value))
    except ua.UaStatusCodeError as error:
        return status_name(error.code)
    return "Good"


async def connect(args):
    client = Client(url=args.url, timeout=10)
    client.session_timeout = 30_000
    if args.secure:
        cert, key, user, password_file = args.secure
        client.application_uri = "urn:featherlift:test-client"
        with open(password_file, encoding="utf-8") as f:
            password = f.readline().rstrip("\n")
        client.set_user(user)
        client.set_password(password)
        await client.set_security(
            SecurityPolicyBasic256Sha256,
            certificate=cert,
            private_key=key,
            mode=ua.MessageSecurityMode.SignAndEncrypt,
        )
    return client


async def main(args):
    async with await connect(args) as client:
        ns = await client.get_namespace_index(NAMESPACE)
        cell = await client.nodes.objects.get_child(f"{ns}:Featherlift")
        variables, writes = {}, {}
        for node in await cell.get_children(nodeclassmask=ua.NodeClass.Variable):
            name = (await node.read_browse_name()).Name
            variables[name], data_value = await describe(node)
            writes[name] = await try_write(node, data_value)
        endpoints = [
            {
                "security_policy": e.SecurityPolicyUri.rsplit("#", 1)[-1],
                "security_mode": e.SecurityMode.name.rstrip("_"),
                "user_tokens": [t.TokenType.name for t in e.UserIdentityTokens],
            }
            for e in await client.get_endpoints()
        ]
        print(json.dumps({
            "namespace_index": ns,
            "variables": variables,
            "writes": writes,
            "endpoints": endpoints,
        }))


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("url")
    parser.add_argument("--secure", nargs=4, metavar=("CERT", "KEY", "USER", "PASSWORD_FILE"))
    asyncio.run(main(parser.parse_args()))
