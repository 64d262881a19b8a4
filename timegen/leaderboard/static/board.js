// The leaderboard's index.html (timegen/leaderboard/page.py): click (or Enter on) a column
// header to sort its table; numbers sort numerically, unknown values last.
function sortBy(th) {
  const table = th.closest("table");
  const index = Array.from(th.parentNode.children).indexOf(th);
  const numeric = th.dataset.type === "number";
  const order = th.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
  const sign = order === "ascending" ? 1 : -1;
  const key = (row) => {
    const raw = row.children[index].dataset.sort;
    return numeric ? (raw === "" ? NaN : parseFloat(raw)) : raw;
  };
  const rows = Array.from(table.tBodies[0].rows);
  rows.sort((a, b) => {
    const x = key(a), y = key(b);
    if (numeric && (isNaN(x) || isNaN(y))) return isNaN(x) - isNaN(y);
    return x < y ? -sign : x > y ? sign : 0;
  });
  rows.forEach((row) => table.tBodies[0].appendChild(row));
  th.parentNode.querySelectorAll("th").forEach((h) => h.removeAttribute("aria-sort"));
  th.setAttribute("aria-sort", order);
}
document.querySelectorAll("table.sortable th").forEach((th) => {
  th.tabIndex = 0;
  th.addEventListener("click", () => sortBy(th));
  th.addEventListener("keydown", (e) => { if (e.key === "Enter") sortBy(th); });
});
