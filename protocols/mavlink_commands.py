"""MAVLink commands of the flight software: COMMAND_LONG, COMMAND_INT, SET_MODE.

It owns a command as a handler sees it (``CommandArgs``), the handlers' contract
(``CommandHandler``: a MAV_RESULT, or one with a reason sent as STATUSTEXT), and
``CommandService``, the part of ``MavlinkEndpoint`` that registers handlers, runs
one on a command (after the signature check for a command that changes the
spacecraft), answers with exactly one truthful COMMAND_ACK and the replies that
follow it, counts the outcome, and serves MAV_CMD_REQUEST_MESSAGE (a read).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from protocols.mavlink import cubesat as mavlink
from protocols.mavlink_signing import SIGNATURE_TEXT

@dataclass(frozen=True)
class CommandArgs:
    """A COMMAND_LONG, COMMAND_INT or SET_MODE as a handler sees it: param1..param7
    (COMMAND_INT's x, y are param5, param6 as plain integers, z is param7; SET_MODE is
    MAV_CMD_DO_SET_MODE with param1 = base_mode, param2 = custom_mode)."""

    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    param5: float
    param6: float
    param7: float
    source: str   # the message it came in: COMMAND_LONG, COMMAND_INT or SET_MODE

    @classmethod
    def of(cls, msg) -> "CommandArgs":
        kind = msg.get_type()
        if kind == "COMMAND_INT":
            return cls(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y),
                       msg.z, kind)
        if kind == "SET_MODE":
            return cls(mavlink.MAV_CMD_DO_SET_MODE, float(msg.base_mode), float(msg.custom_mode),
                       0.0, 0.0, 0.0, 0.0, 0.0, kind)
        return cls(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                   msg.param7, kind)


# CommandArgs -> MAV_RESULT, or (MAV_RESULT, reason text sent as STATUSTEXT with the ACK).
# A handler validates everything before it answers ACCEPTED: the ACK is the only answer.
CommandHandler = Callable[[CommandArgs], "int | tuple[int, str]"]


@dataclass
class ServedCommand:
    handler: CommandHandler
    changes_spacecraft: bool


# the reason a handler's non-accepting MAV_RESULT is counted under
RESULT_REASON = {mavlink.MAV_RESULT_DENIED: "invalid", mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "state",
                  mavlink.MAV_RESULT_FAILED: "failed", mavlink.MAV_RESULT_UNSUPPORTED: "unsupported"}


class CommandService:
    """Command handling of ``MavlinkEndpoint`` (a mixin: it uses the endpoint's
    ``mav``, ``send``, ``send_statustext``, ``stats``, ``check_signature``,
    ``_count_refusal``, ``_commands``, ``_after_ack`` and ``message_providers``)."""

    def register_command(self, command: int, handler: CommandHandler,
                         changes_spacecraft: bool = True) -> None:
        """Serve ``command`` (COMMAND_LONG and COMMAND_INT; MAV_CMD_DO_SET_MODE also
        serves SET_MODE); the handler returns a MAV_RESULT, or (MAV_RESULT, reason)."""
        self._commands[command] = ServedCommand(handler, changes_spacecraft)


    def _request_message(self, cmd: CommandArgs):
        """MAV_CMD_REQUEST_MESSAGE: ACK, then the message (a read: no signature needed)."""
        msg_id = cmd.param1
        if not (math.isfinite(msg_id) and msg_id == int(msg_id)):
            return mavlink.MAV_RESULT_DENIED, f"request of message {msg_id:.4g} refused: not a message id"
        provider = self.message_providers.get(int(msg_id))
        if provider is None:
            return mavlink.MAV_RESULT_UNSUPPORTED
        replies = provider(cmd.param2)
        if replies is None:
            return mavlink.MAV_RESULT_DENIED, f"request of message {int(msg_id)}: no entry {cmd.param2:.4g}"
        self._after_ack.extend(replies)
        return mavlink.MAV_RESULT_ACCEPTED


    def _handle_command(self, msg, args: CommandArgs, prefix: str, signed: bool = False) -> None:
        cmd = self._commands.get(args.command)
        result, text = mavlink.MAV_RESULT_UNSUPPORTED, ""
        verdict = "ok" if signed or (cmd is not None and not cmd.changes_spacecraft) else self.check_signature(msg)
        if cmd is None:
            self._count_refusal(prefix, "unsupported")
        elif verdict != "ok":
            result, text = mavlink.MAV_RESULT_DENIED, f"command {args.command} refused: {SIGNATURE_TEXT[verdict]}"
            self._count_refusal(prefix, verdict)
        else:
            try:
                outcome = cmd.handler(args)
                result, text = (outcome if isinstance(outcome, tuple) else (outcome, ""))
                result = int(result)
            except Exception:   # a bad handler must not kill the flight software
                result, text = mavlink.MAV_RESULT_FAILED, f"command {args.command} failed"
                self.stats["handler_error"] += 1
            if result == mavlink.MAV_RESULT_ACCEPTED:
                self.stats[f"{prefix}_accepted"] += 1
            else:
                self._count_refusal(prefix, RESULT_REASON.get(result, "failed"))
        if prefix == "cmd" and result not in (mavlink.MAV_RESULT_ACCEPTED,):
            self.stats["cmd_refused"] += 1
        ack_for = mavlink.MAVLINK_MSG_ID_SET_MODE if args.source == "SET_MODE" else args.command
        self.send(self.mav.command_ack_encode(ack_for, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        replies, self._after_ack = self._after_ack, []
        for reply in replies:
            self.send(reply)
        if text:
            self.send_statustext(text, mavlink.MAV_SEVERITY_WARNING)
