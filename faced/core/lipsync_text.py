"""Known text, live: a text's phones aligned to the recognised phone stream.

Pure module (stdlib only).  A TTS engine sends the text it is about to speak
(``/faced/lipsync/text``); PocketSphinx's own alignment search needs the whole audio (and
stalled at pauses when streamed), so :class:`TextAligner` aligns the text's phone
sequence (ARPAbet, from the dictionary) to the phones the streaming recogniser hears, by
dynamic programming, as they arrive.  The text gives the phones' identity (p/b/m where
the recogniser heard silence or a vowel), the recogniser their timing.

The alignment is semi-global: the text may start anywhere in what is heard (before it
starts, heard phones are free) and the part of the text not yet spoken costs nothing.
Scores (maximised): the same phone +1, the same viseme ``same_viseme`` (+0.5), the same
manner (stop, nasal, fricative, liquid or vowel: what the recogniser confuses)
``same_manner`` (+0.2), a stop on a heard silence shorter than ``closure_s`` (its
closure) ``closure`` (+0.3), another phone ``other`` (-0.5), a text phone the
recogniser missed ``skip_text`` (-0.6), a heard phone the text lacks ``skip_heard``
(-0.4); the recogniser's silences are free (pauses between words).  Only the tail after
the committed part is re-aligned (at most ``window`` text phones): a match whose heard
phone ended ``commit_s`` before the newest heard phone is final.
"""

from __future__ import annotations

from dataclasses import dataclass

from faced.core.lipsync_track import Phone
from faced.core.visemes import phone_visemes

__all__ = ["TextAligner", "TextParams"]


@dataclass(frozen=True)
class TextParams:
    """The aligner's costs and windows (module docstring)."""

    same_viseme: float = 0.5
    same_manner: float = 0.2
    closure: float = 0.3
    closure_s: float = 0.15
    other: float = -0.5
    skip_text: float = -0.6
    skip_heard: float = -0.4
    window: int = 40
    commit_s: float = 0.5


_MANNER = {p: k for k, ps in (("stop", "P B T D K G"), ("nasal", "M N NG"),
                               ("fricative", "F V TH DH S Z SH ZH HH CH JH"), ("liquid", "L R W Y ER"),
                               ("vowel", "AA AE AH AO AW AY EH EY IH IY OW OY UH UW"))
           for p in ps.split()}


def _base(phone: str) -> str:
    return phone.strip().upper().rstrip("012")


def _silent(phone: str) -> bool:
    return phone_visemes(phone)[0][0] == "sil"


class TextAligner:
    """Consumes the text's phones once and the recogniser's phones (times in s of audio)
    repeatedly; emits the text's phones with the heard timing (:meth:`update`)."""

    def __init__(self, phones: list[str], start: float = 0.0, params: TextParams | None = None) -> None:
        self.params = params or TextParams()
        self.expected = [_base(p) for p in phones if not _silent(p)]
        self.start = start                 # audio time the text arrived (heard phones before: ignored)
        self.cursor = 0                    # text phones committed
        self.committed: list[Phone] = []
        self._commit_t = start             # heard phones before this are settled
        self._tentative: list[Phone] = []

    @property
    def done(self) -> bool:
        """Every phone of the text is committed."""
        return self.cursor >= len(self.expected)

    @property
    def matched(self) -> int:
        """Text phones placed so far (committed and tentative)."""
        return self.cursor + sum(1 for p in self._tentative if p.confidence >= 0.0 and not _silent(p.phone))

    def _score(self, e: str, h: str) -> float:
        if e == h:
            return 1.0
        if phone_visemes(e)[0][0] == phone_visemes(h)[0][0]:
            return self.params.same_viseme
        if _MANNER.get(e, "?") == _MANNER.get(h, "!"):
            return self.params.same_manner
        return self.params.other

    def update(self, heard: list[Phone]) -> list[Phone]:
        """The text's phones placed on ``heard`` so far (committed + tentative), with the
        heard silences kept; phones the text does not have are dropped."""
        p = self.params
        hs = [h for h in heard if h.end > self._commit_t and h.start >= self.start - 1e-9]
        exp = self.expected[self.cursor: self.cursor + p.window]
        if not hs or not exp:
            return self.committed + self._tentative
        n, m = len(exp), len(hs)
        free_start = self.cursor == 0
        ninf = float("-inf")
        d = [[ninf] * (m + 1) for _ in range(n + 1)]
        back = [[0] * (m + 1) for _ in range(n + 1)]     # 1 match, 2 skip text, 3 skip heard
        d[0][0] = 0.0
        for j in range(1, m + 1):
            sil = _silent(hs[j - 1].phone)
            d[0][j] = d[0][j - 1] + (0.0 if free_start or sil else p.skip_heard)
            back[0][j] = 3
        for i in range(1, n + 1):
            d[i][0] = d[i - 1][0] + p.skip_text
            back[i][0] = 2
            e = exp[i - 1]
            row, prev = d[i], d[i - 1]
            stop = _MANNER.get(e) == "stop"
            for j in range(1, m + 1):
                hp = hs[j - 1]
                sil = _silent(hp.phone)
                best, how = prev[j] + p.skip_text, 2
                c = row[j - 1] + (0.0 if sil else p.skip_heard)
                if c > best:
                    best, how = c, 3
                if not sil or (stop and hp.end - hp.start < p.closure_s):
                    c = prev[j - 1] + (p.closure if sil else self._score(e, _base(hp.phone)))
                    if c > best:
                        best, how = c, 1
                row[j], back[i][j] = best, how
        # free end on the text: the part not yet spoken costs nothing
        i_end = max(range(n + 1), key=lambda i: (d[i][m], i))
        pairs: list[tuple[int, int]] = []            # (text index or -1, heard index or -1)
        i, j = i_end, m
        while i > 0 or j > 0:
            how = back[i][j]
            if how == 1:
                pairs.append((i - 1, j - 1))
                i, j = i - 1, j - 1
            elif how == 2:
                pairs.append((i - 1, -1))
                i -= 1
            else:
                pairs.append((-1, j - 1))
                j -= 1
        pairs.reverse()
        placed = self._place(pairs, exp, hs)
        # commit what is settled
        newest = hs[-1].end
        settled = [k for k, (ph, ti) in enumerate(placed) if ph.end <= newest - p.commit_s]
        if settled:
            last = settled[-1]
            through = max((ti for ph, ti in placed[: last + 1] if ti >= 0), default=-1)
            self.committed.extend(ph for ph, _ in placed[: last + 1])
            self.cursor += through + 1
            self._commit_t = placed[last][0].end
            placed = placed[last + 1:]
        self._tentative = [ph for ph, _ in placed]
        return self.committed + self._tentative

    def _place(self, pairs: list[tuple[int, int]], exp: list[str], hs: list[Phone]
               ) -> list[tuple[Phone, int]]:
        """Phones from the alignment: a matched text phone takes its heard phone's time;
        text phones the recogniser missed share the time of the next matched one; heard
        silences stay; other heard phones are dropped (their time goes to the previous
        phone)."""
        out: list[tuple[Phone, int]] = []
        pending: list[int] = []                # skipped text phones waiting for a time
        for ti, hi in pairs:
            if hi < 0:
                pending.append(ti)
                continue
            h = hs[hi]
            if ti < 0:
                if _silent(h.phone):
                    out.append((Phone("SIL", h.start, h.end, h.confidence), -1))
                elif out and not _silent(out[-1][0].phone):
                    prev, pti = out[-1]
                    out[-1] = (Phone(prev.phone, prev.start, h.end, prev.confidence), pti)
                continue
            group = pending + [ti]
            pending = []
            step = (h.end - h.start) / len(group)
            for k, g in enumerate(group):
                out.append((Phone(exp[g], h.start + k * step, h.start + (k + 1) * step, h.confidence), g))
        return out
