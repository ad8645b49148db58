"""The avatar's scene document: it declares its streams (14496-1 §7.2.6.5), an IOD with the
scene and OD ESs, and at time 0 an ObjectDescriptorUpdate with the FBA ES and (with a face) the
TTSI ES that the Face's ``ttsSource`` AudioSource names, then the SceneReplace of its nodes.
"""

from __future__ import annotations

from bifs.nodes import Node, Use, make_node
from bifs.scene import AccessUnit, Descriptor, ObjectDescriptorUpdate, SceneDocument, SceneReplace
from mp4fba.compositor.model import BodyModel, FaceModel
from mp4fba.compositor.scene_nodes import body_node, face_node, quantization_node

# The avatar scene's streams (14496-1 §7.2.6.5): ES_IDs 1 and 2 in the IOD, the FBA and TTSI
# ESs in the object descriptors of an ObjectDescriptorUpdate at time 0 (OD ID = ES_ID).
SCENE_ES_ID = 1
OD_ES_ID = 2
FBA_ES_ID = 3
TTS_ES_ID = 4
PROFILES = {  # ODProfileLevelIndication etc.: 0xFE "no profile specified", 0x63 Simple FBA @ L1
    "ODProfileLevelIndication": 254,
    "sceneProfileLevelIndication": 254,
    "audioProfileLevelIndication": 254,
    "visualProfileLevelIndication": 0x63,
    "graphicsProfileLevelIndication": 254,
}


def _es_descriptor(
    es_id: int, stream_type: int, object_type: int, config: Descriptor | None = None
) -> Descriptor:
    """An ES_Descriptor (XMT-A form) with its DecoderConfigDescriptor and SL predefined 2."""
    dcd = Descriptor(
        "DecoderConfigDescriptor",
        {"objectTypeIndication": str(object_type), "streamType": str(stream_type)},
    )
    if config is not None:
        dcd.children.append(Descriptor("decSpecificInfo", children=[config]))
    sl = Descriptor("SLConfigDescriptor", children=[Descriptor("predefined", {"value": "2"})])
    return Descriptor(
        "ES_Descriptor",
        {"ES_ID": f"es{es_id}", "binaryID": str(es_id)},
        [Descriptor("decConfigDescr", children=[dcd]), Descriptor("slConfigDescr", children=[sl])],
    )


def _descriptors(*esds: Descriptor) -> Descriptor:
    return Descriptor("Descr", children=[Descriptor("esDescr", children=list(esds))])


def avatar_iod() -> Descriptor:
    """The InitialObjectDescriptor: the scene (BIFS v2, streamType 3) and OD (1) streams."""
    bifs_config = Descriptor(
        "BIFSv2Config", children=[Descriptor("commandStream", {"pixelMetric": "false"})]
    )
    profiles = Descriptor("Profiles", {k: str(v) for k, v in PROFILES.items()})
    return Descriptor(
        "InitialObjectDescriptor",
        {"objectDescriptorID": "od1", "binaryID": "1"},
        [
            profiles,
            _descriptors(
                _es_descriptor(SCENE_ES_ID, 3, 2, bifs_config), _es_descriptor(OD_ES_ID, 1, 1)
            ),
        ],
    )


def avatar_object_descriptors(face: bool, body: bool) -> ObjectDescriptorUpdate:
    """One OD per stream the avatar plays: the FBA (visual 0x04, OTI 0x20 MPEG-4 Visual) and,
    with a face, the TTSI speech (audio 0x05, OTI 0x40 MPEG-4 Audio) its ttsSource names."""
    streams = [(FBA_ES_ID, 4, 0x20)] if face or body else []
    if face:
        streams.append((TTS_ES_ID, 5, 0x40))
    return ObjectDescriptorUpdate(
        [
            Descriptor(
                "ObjectDescriptor",
                {"objectDescriptorID": f"od{es_id}", "binaryID": str(es_id)},
                [_descriptors(_es_descriptor(es_id, stream_type, object_type))],
            )
            for es_id, stream_type, object_type in streams
        ]
    )


def avatar_document(face: FaceModel | None, body: BodyModel | None) -> SceneDocument:
    """A scene with the face and/or body under one Group: the IOD in the Header, then at time 0
    the ObjectDescriptorUpdate of the FBA and TTSI streams and the SceneReplace."""
    children: list[Node | Use] = []
    if face is not None:
        node = face_node(face)
        speech = make_node("AudioSource", "SPEECH", url=[f"od://od{TTS_ES_ID}"], numChan=1)
        node.fields["ttsSource"] = speech
        children.append(node)
    if body is not None:
        children.append(body_node(body))
    if children:
        children.insert(0, quantization_node(children))
    root = make_node("Group", children=children)
    update = avatar_object_descriptors(face is not None, body is not None)
    return SceneDocument(
        iod=avatar_iod(),
        access_units=[
            AccessUnit(0.0, [update], stream="od"),
            AccessUnit(0.0, [SceneReplace(root, use_names=True)]),
        ],
    )
