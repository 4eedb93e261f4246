"""A real OPC UA client for the OPC UA test (server/app/tests/opcua/main.rs).

usage: read_all.py opc.tcp://HOST:PORT/

Connects anonymously (security None), finds the namespace urn:featherlift:cell, browses
Objects/Featherlift, reads every variable (value, status, data type, rank, dimensions, access
levels, description), then tries to write each one back with its own value, and prints one JSON
object on stdout: {"namespace_index", "variables": {name: {...}}, "writes": {name: status}}.
NaN is printed as null (JSON has no NaN).
"""

import asyncio
import json
import math
import sys

from asyncua import Client, ua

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
    return {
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


async def main(url):
    client = Client(url=url, timeout=10)
    client.session_timeout = 30_000
    async with client:
        ns = await client.get_namespace_index(NAMESPACE)
        cell = await client.nodes.objects.get_child(f"{ns}:Featherlift")
        variables, writes = {}, {}
        for node in await cell.get_children(nodeclassmask=ua.NodeClass.Variable):
            name = (await node.read_browse_name()).Name
            variables[name], data_value = await describe(node)
            writes[name] = await try_write(node, data_value)
        print(json.dumps({"namespace_index": ns, "variables": variables, "writes": writes}))


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1]))
